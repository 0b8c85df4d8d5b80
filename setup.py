"""Packaging beyond what pyproject.toml can say: the browser side goes into the wheel.

In the checkout ``static/`` sits beside ``server/`` (plain JavaScript, no build step). The
wheel installs it as the package ``server.static``, so an installed giveway finds its pages
(``server.settings.STATIC_DIR``) without a checkout. Everything else is in pyproject.toml.
"""

from setuptools import find_packages, setup

PACKAGES = find_packages(include=["sim*", "learners*", "study*", "server*", "migrations*"])

setup(
    packages=[*PACKAGES, "server.static"],
    package_dir={"server.static": "static"},
)
