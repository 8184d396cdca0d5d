"""Pictures of a recording: the rerun views drawn with matplotlib from an MCAP file."""
