"""cosim: the walking-pattern filter of Tarkesh Esfahani & Elahinia for SMA-actuated bipeds."""

__version__ = "0.1.0"
