"""The loop as a Lur'e system (``lure``), the planing sector and the circle criterion
(``circle``), and the Riccati region-of-attraction estimate (``riccati_roa``)."""
