"""PFAvatar: personalized 3D avatars from Outfit-of-the-Day photo albums."""

__version__ = "0.1.0"
