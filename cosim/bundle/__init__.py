"""In an installed wheel: the project's FMUs (fmus/, fmus/fmi3/), Modelica sources and shipped
scenarios, copied here by the build (pyproject.toml's package-dir).  In a checkout this folder is
empty and cosim/fmi/bundled.py uses the repository's own folders."""
