"""Diagram files and what is done with them: everything ``cosim`` does beyond parsing its arguments.

What a diagram file is:

* ``study``          -- ``Study``: what a diagram file offers (build, run defaults, scenarios,
  metrics, report, comparison, FMU swaps), one object;
* ``scenarios``, ``schema`` -- named parameter sets (one TOML file each) checked against a schema;
* ``diagram_file``   -- a diagram file (or a system file, read through ``cosim.ssp``) loaded as a
  ``Study``; ``--set`` values.

What is done with one:

* ``runner``         -- one run into an output folder (``cosim run``), taking one ``RunOptions``
  (``options``); its jobs each in a module: ``configuration`` (what the run is, checked, as
  ``--resume`` compares it), ``out_folder``, ``swaps`` (blocks replaced by FMUs), ``signals``,
  ``checkpoints``, ``outputs`` (results, summary, figures), ``run_inputs`` (what feeds the
  unconnected inputs: ``input_file``, start values, ``events`` applied by ``event_schedule``,
  the names resolved by ``targets``);
* ``sweep``          -- a set of runs, compared (``cosim sweep``), with ``parameter_study`` (grids,
  samples, run names), ``executors`` (in this process, or each run in its own), ``dask_executor``
  (a Dask cluster), ``worker_preload`` (what a fork server does once), ``metrics_table``,
  ``sensitivity`` and ``progress`` (the bars);
* ``view``           -- ``cosim view``: a run or sweep folder in the browser, served or exported as
  one HTML file (``view_page.html``), with ``view_data`` (what it shows, read from the folder);
* ``export``         -- a diagram file's diagram as an SSP system of FMUs (``cosim export-ssp``);
* ``determinism``    -- ``cosim check-determinism``: the same bits under every CPU kernel choice?
  A tool users run on diagram files, hence here and not beside the master.

Belongs here: whatever needs a diagram file, a system file taken as one, or an output folder; so
whatever needs both system files and studies lives here, and ``cosim.ssp`` converts system files
<-> ``Diagram`` only. A new executor or parameter-study method is a module or a class here. Not
here: argument parsing (``cosim.cli``), how a diagram is stepped (``cosim.master``). It may import
every layer below it; only ``cosim.cli`` imports it (tests/test_layers.py).
"""
