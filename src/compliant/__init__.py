"""compliant: compliance control of collaborating industrial robots.

Motion and force control together, on one robot or on two that share a
work-piece, after the M.Sc. thesis *Compliance control of collaborating
robots* (Staubli RX160 / RX160L, ATI Delta F/T sensor, 250 Hz).
"""

__version__ = "0.1.0"
