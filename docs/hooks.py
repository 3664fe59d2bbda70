"""mkdocs hooks: the site's name carries the package's version (written once, in halo_vrp)."""

from halo_vrp import __version__


def on_config(config):
    config["site_name"] = f"halo-vrp {__version__}"
    return config
