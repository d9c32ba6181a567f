"""Raw recordings at the boundary: schema, readers, checks, repairs, alignment, ingest.

``recording`` (the format of ``docs/recording-format.md``: Parquet, CSV,
rosbag2), ``validation`` (checks and repairs, every problem with file, column,
row and time), ``alignment`` (pose and wrench on one time base), ``ingest``
(read → repair → validate → align for a dataset). Nothing here knows whether a
recording came from a lab or from the simulated world.
"""
