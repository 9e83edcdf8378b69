"""Controllers: the named designs (``controllers``), gain files with their operating point
(``gain_files``), gain scheduling along a profile (``scheduling``) and the constrained MPC
(``mpc``)."""
