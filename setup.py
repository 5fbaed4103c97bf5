"""Packaging glue that pyproject.toml cannot express: the top-level missions/ folder is installed
as the package ``groundplanner.missions`` (bundled scenarios found by a plain ``pip install .``)."""

from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["groundplanner", "groundplanner.*"]) + ["groundplanner.missions"],
    package_dir={"groundplanner.missions": "missions"},
    package_data={"groundplanner": ["data/**/*"], "groundplanner.missions": ["**/*"]},
)
