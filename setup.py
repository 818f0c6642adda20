"""Package layout for setuptools (the metadata is in pyproject.toml).

The model files stay in the repository's top-level ``models/``; wheels and sdists carry them as the
package data of ``cvts_mbs.models`` (installed as ``cvts_mbs/models/``, where `cvts_mbs.config.MODELS_DIR`
finds them; a source tree or an editable install uses ``models/`` itself).
"""

from setuptools import find_namespace_packages, find_packages, setup

#: models/ and its sub-folders as the (data-only) packages cvts_mbs.models, cvts_mbs.models.rails, ...
MODEL_PACKAGES = ["cvts_mbs." + name for name in find_namespace_packages(include=["models", "models.*"],
                                                                         exclude=["*__pycache__*"])]
#: The kinds of file in models/: model files, rail outlines, their sources, licences and scripts.
MODEL_FILES = ["*.toml", "*.csv", "*.md", "*.txt", "*.py"]

setup(
    packages=find_packages(include=["cvts_mbs", "cvts_mbs.*"]) + MODEL_PACKAGES,
    package_dir={"cvts_mbs.models": "models"},
    package_data={name: MODEL_FILES for name in MODEL_PACKAGES},
)
