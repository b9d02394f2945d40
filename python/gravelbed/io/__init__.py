"""Files in, files out; no physics: ``atomic`` (the one atomic writer), ``hashing`` (file and JSON
SHA-256), ``lock`` (output-folder locks), ``vtu`` (ParaView series); target layout adds tables and dumps."""
