"""The package version, in a leaf module: modules that hash it into their keys
(:attr:`etnav.study.settings.SweepSettings.key`, the robustness cell keys) read it from
here rather than from :mod:`etnav`, which imports them (no import loop)."""

__version__ = "0.2.0.dev0"
