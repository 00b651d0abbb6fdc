"""revlight's config groups (installed as the package ``revlight.conf`` for Hydra)."""
