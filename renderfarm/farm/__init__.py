"""Many frames: the render job, frame specs and names, the manifest, the run loop and its executors
(local worker processes or Dask), the folder lock and progress."""
