"""FMI 2.0 co-simulation adapters of the uuv-cosim components, built with pythonfmu (DESIGN.md section 5).

One small adapter module per FMU (``plant``, ``disturbance``, ...) on the shared base of
:mod:`fmus._ports`; :mod:`fmus.build` bundles an adapter with the ``components`` package and builds
the FMU. Inside a built FMU this package is loaded under a private alias, so it must not import
itself by absolute name: keep this file free of imports.
"""
