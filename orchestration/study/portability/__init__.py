"""The system in other tools: the portable bundle (``export``), every engine side by side
(``compare``), the environment a C host needs (``hostenv``) and the bundle's own files (``bundle/``)."""
