"""The command line, ``aoi-des``: a thin layer over the public API (see :mod:`aoi_des.cli.main`)."""
