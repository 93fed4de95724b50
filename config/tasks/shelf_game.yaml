# The online shelf-assembly game of the paper's online study (Sec. VI); tokens as in the data.
name: shelf_game
parts: [long_column, short_column, shelf]
primary_actions: [cl, cr, s1l, s1r, s2l, s2r, s3l, s3r, s4l, s4r, s5l, s5r]
secondary_actions:
  lr_left: long_column
  lr_right: long_column
  sm_left: short_column
  sm_right: short_column
  sf1: shelf
  sf2: shelf
  sf3: shelf
  sf4: shelf
  sf5: shelf
display_names:
  cl: connect left column
  cr: connect right column
# The parts each connection needs (for events_from: needs): the columns are screwed to the
# frame, the shelves to the columns.
needs:
  cl: [long_column, short_column]
  cr: [long_column, short_column]
  s1l: [shelf]
  s1r: [shelf]
  s2l: [shelf]
  s2r: [shelf]
  s3l: [shelf]
  s3r: [shelf]
  s4l: [shelf]
  s4r: [shelf]
  s5l: [shelf]
  s5r: [shelf]
# Seconds a person takes, for `assembly_assist simulate` (anticipation/timing.py says how these
# come from this task's data: the median fastest round of rounds 5-7, 44 s, over its 21 actions;
# a part taken from the tray or the handover: MTM-1 reach, grasp, move, release).
timing:
  connect: 2.1
  fetch: 2.1
  take: 1.1
