"""The scenarios and sweep files shipped with swarmsim: this folder installs as the package
``swarmsim.scenarios``, its YAML files and maps as package data (found by name through
:mod:`swarmsim.shipped`)."""
