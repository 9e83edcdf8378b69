"""Reports: sections that render from data (result objects or summary dicts), after the
studies computed them; :func:`reproduce` is the ``make reproduce`` entry point."""

from .markdown_report import reproduce

__all__ = ["reproduce"]
