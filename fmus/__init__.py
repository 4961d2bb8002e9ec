"""Sources of FMUs: blocks written to be exported with ``cosim export-fmu`` (build output: fmus/build/)."""
