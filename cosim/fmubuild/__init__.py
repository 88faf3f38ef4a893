"""Building FMUs from the project's Modelica sources: pymoca front end, CasADi C code, and the
project's own FMI layer in C (the FMI layer and packaging are the next step of issue 3)."""
