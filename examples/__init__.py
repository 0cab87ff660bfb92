"""The examples gallery: small games (run as scripts) and copy-from plugins (``examples.plugins``)."""
