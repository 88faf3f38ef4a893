"""Building FMUs from the project's Modelica sources: pymoca front end, CasADi C code, and the
project's own FMI layer in C, packaged as FMI 2.0 and 3.0 FMUs."""
