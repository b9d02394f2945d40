"""Files in, files out; no physics: ``atomic`` (the one atomic writer), ``hashing`` (file and JSON
SHA-256), ``lock`` (output-folder locks), ``tables`` (Parquet with metadata, CSV with a sidecar), ``dump``
(LAMMPS/LIGGGHTS dumps), ``vtk`` and ``vtu`` (ParaView), ``load`` (a snapshot from either kind of file),
``samples`` (users' sample files) and ``paths`` (folders found relative to the package)."""
