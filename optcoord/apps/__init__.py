"""Applications of the report's designs: adaptive tracking (Sec. 5.3), formation control
(Sec. 6.1) and coverage control (Sec. 6.2).  Added by later capabilities."""
