from .cli import main

if __name__ == "__main__":  # guarded: a sweep's worker processes may import this module
    raise SystemExit(main())
