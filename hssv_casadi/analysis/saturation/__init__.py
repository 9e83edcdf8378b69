"""Regions certified with both servo limits: the ellipsoid LMI (``saturation_lmi``), the hull
of ellipsoids (``saturation_hull``), the quartic SOS certificate (``saturation_sos`` on the
forms of ``sos``) and the synthesis of a law maximising the region (``saturation_synthesis``)."""
