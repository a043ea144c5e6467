"""Sweeps: sweep files and their points, Dask execution, the Parquet dataset, the vectorised
stability path of the linear plants, and the sweep report."""
