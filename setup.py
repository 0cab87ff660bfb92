"""Package discovery for the card's layout: each top-level folder installs as a
``pixel_terrain`` subpackage, and every package beneath it is found, not listed."""

from setuptools import find_packages, setup

FOLDERS = {
    "pixel_terrain": "pixel_terrain",
    "pixel_terrain.engine": "engine",
    "pixel_terrain.components": "components",
    "pixel_terrain.systems": "systems",
    "pixel_terrain.demo": "demo",
}

packages = []
for package, folder in FOLDERS.items():
    packages.append(package)
    packages += [f"{package}.{sub}" for sub in find_packages(folder)]

setup(package_dir=FOLDERS, packages=packages)
