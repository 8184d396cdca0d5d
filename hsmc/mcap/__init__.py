"""hsmc's MCAP recordings: the channel conventions, the writer and the reader, ``hsmc mcap
info|recover`` and ``hsmc score``. Each channel is one zenoh key with its encoding in the
channel metadata, so a recording replays as the exact zenoh traffic it captured."""
