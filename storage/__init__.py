"""File helpers that every occbench package may import: it imports none of them (design.md).

storage.atomic: files that appear whole or not at all. storage.dataset_layout: the names and
the manifest of a dataset folder, shared by the writer (lidar.dataset) and the reader
(completion.data).
"""
