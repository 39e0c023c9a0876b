"""uuv-cosim components: the UUV plant, disturbance generator, observer, MPC and references as plain Python.

Nothing here knows of FMI. Every module uses relative imports only, so an FMU can bundle this package
and load it under a private name (see ``fmus/_ports.py``).
"""
