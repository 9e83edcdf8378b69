"""Flight code: a controller Function exported as self-contained C99 (docs/flight-code.md)."""
