"""The studies of the paper: Table 3 and Fig. 7 (:mod:`.table3`), the comparison of §3.3 (Figs.
14-15, :mod:`.comparison`) and the statistics they report (:mod:`.stats`)."""
