"""stbphd's Hydra plugins, installed as the package `hydra_plugins.stbphd` (pyproject.toml's
package-dir), where Hydra looks for plugins: the interleaved launcher
(interleaved_launcher.py). Import them by that name only."""
