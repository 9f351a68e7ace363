"""Runs out of the store, into the files other tools read: CSV (Excel), Parquet, MDF4
(asammdf's GUI), TDMS and an SI MCAP (PlotJuggler, Foxglove)."""
