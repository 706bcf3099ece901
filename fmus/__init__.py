"""pythonfmu wrappers of the components and the FMU/SSP build.

``topfuel.fmus.slave``    generic ``TopfuelSlave`` (bundled into every FMU)
``topfuel.fmus.build``    ``build_fmus``, ``build_ssp``
``topfuel.fmus.ssp``      SystemStructure.ssd / .ssv generation and checks
``topfuel.fmus.archive``  ``safe_extract`` for .fmu/.ssp archives

This file is bundled into the FMUs too: keep it free of imports.
"""
