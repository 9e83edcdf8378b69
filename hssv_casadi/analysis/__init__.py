"""Analysis on matrices and results, by method family: ``linear`` (linearisation, trim,
minimal realisations), ``design`` (placement, LQR, LADRC), ``lure`` (circle criterion, Riccati
ROA), ``lpv`` (speed-varying loops), ``saturation`` (certificates with the servo limits)."""
