"""The bundled URDF files; this folder is installed as the package ``pd_ilc.urdf``."""
