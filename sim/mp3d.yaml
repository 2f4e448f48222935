# Matterport3D region codes (mp3d/regions.json `label_info`) as room names the
# ontology knows (`contracts/ontology.yaml`: class names or synonyms). A code
# left out (z "other room", Z "junk", B "bar", - "no label") gives no region:
# perception then reports none, as a robot unsure of the room type would.
regions:
  a: bathroom
  b: bedroom
  c: closet
  d: dining room
  e: foyer
  f: family room
  g: garage
  h: hallway
  i: library
  j: laundry room
  k: kitchen
  l: living room
  m: office        # meeting / conference room
  n: lounge
  o: office
  p: porch         # porch, terrace, deck, driveway (outdoors, ground level)
  r: open area     # rec / game room
  s: staircase
  t: bathroom      # a small room with only a toilet
  u: utility room
  v: theater
  w: gym
  x: patio         # outdoor areas with grass, plants, trees
  y: balcony
  C: office        # classroom
  D: dining room   # dining booth
  S: spa
