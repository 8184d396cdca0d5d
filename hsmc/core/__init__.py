"""Pure numpy/scipy core: no zenoh, rerun, mcap, clocks, threads or files."""
