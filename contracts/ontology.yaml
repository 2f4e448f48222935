# Label ontology: every class a contract, rule, evidence packet or scene may
# name. `synonyms` are natural-language names (used by the instantiator and
# accepted wherever a label is written); `similar` lists classes a detector may
# confuse this one with. Kinds: object, door, room, landmark, structure.
version: 1
classes:
  # ---- rooms
  bedroom:      { kind: room, synonyms: [bed room, master bedroom, guest room, guest bedroom, nursery] }
  bathroom:     { kind: room, synonyms: [bath room, restroom, washroom, toilet room, powder room, half bath, tub room, shower room] }
  closet:       { kind: room, synonyms: [walk in closet, wardrobe room, pantry closet] }
  hallway:      { kind: room, synonyms: [hall, corridor, hallway area, passage, passageway, walkway] }
  kitchen:      { kind: room, synonyms: [kitchenette, cooking area] }
  living_room:  { kind: room, synonyms: [lounge, family room, sitting room, sitting area, living area, den, tv room, great room] }
  dining_room:  { kind: room, synonyms: [dining area, dining hall, breakfast nook] }
  office:       { kind: room, synonyms: [study, work room, workspace, reception] }
  laundry:      { kind: room, synonyms: [laundry room, utility room, washroom area, mud room, mudroom] }
  pantry:       { kind: room, synonyms: [larder, storage room, storeroom] }
  foyer:        { kind: room, synonyms: [entryway, entry, entrance hall, lobby, vestibule] }
  garage:       { kind: room, synonyms: [carport] }
  balcony:      { kind: room, synonyms: [porch, patio, deck, terrace, veranda] }
  gym:          { kind: room, synonyms: [exercise room, workout room, fitness room] }
  library:      { kind: room, synonyms: [reading room] }
  spa:          { kind: room, synonyms: [sauna] }
  staircase:    { kind: room, synonyms: [stairwell, landing, stair landing] }
  theater:      { kind: room, synonyms: [theater room, theatre, movie room, home theater, media room, cinema] }
  open_area:    { kind: room, synonyms: [open space, large room, main room, lobby area] }
  # ---- doors and openings
  door:         { kind: door, synonyms: [doors, doorway, doorways, door way, entrance, exit, opening, doorframe, door frame, threshold, entry door, front door, back door], similar: [glass_door, wooden_door] }
  double_doors: { kind: door, synonyms: [double door, french doors, french door, double wooden doors, double glass doors], similar: [door, glass_door] }
  archway:      { kind: door, synonyms: [arch, arched doorway, arched opening], similar: [door] }
  sliding_door: { kind: door, synonyms: [sliding doors, sliding glass door, sliding glass doors, slider], similar: [glass_door] }
  wooden_door:  { kind: door, synonyms: [wood door, brown door], similar: [door] }
  glass_door:   { kind: door, synonyms: [glass doors, screen door], similar: [sliding_door, door] }
  # ---- structure and landmarks
  stairs:       { kind: structure, synonyms: [stair, staircase steps, steps, stairway, step], similar: [banister] }
  banister:     { kind: structure, synonyms: [railing, rail, handrail, bannister, balustrade], similar: [stairs] }
  window:       { kind: structure, synonyms: [windows, glass wall], similar: [mirror, glass_door] }
  wall:         { kind: structure, synonyms: [walls] }
  column:       { kind: structure, synonyms: [pillar, columns, pillars, post] }
  fireplace:    { kind: landmark, synonyms: [fire place, hearth, mantle, mantel] }
  rug:          { kind: landmark, synonyms: [carpet, mat, runner, doormat] }
  painting:     { kind: landmark, synonyms: [picture, artwork, art, portrait, poster, photo, photograph, framed picture] }
  clock:        { kind: landmark, synonyms: [wall clock, grandfather clock] }
  pool:         { kind: landmark, synonyms: [swimming pool, hot tub area, pool area] }
  sign:         { kind: landmark, synonyms: [exit sign, signs, signboard] }
  fountain:     { kind: landmark, synonyms: [water fountain] }
  altar:        { kind: landmark, synonyms: [alter, pulpit, podium] }
  divider:      { kind: structure, synonyms: [room divider, partition, screen divider] }
  elevator:     { kind: structure, synonyms: [lift, elevators] }
  corner:       { kind: structure, synonyms: [corners] }
  # ---- objects
  bed:          { kind: object, synonyms: [beds, bunk bed, crib], similar: [sofa] }
  sink:         { kind: object, synonyms: [basin, washbasin, wash basin, sinks, vanity sink], similar: [bathtub, counter] }
  toilet:       { kind: object, synonyms: [commode, toilets], similar: [chair] }
  bathtub:      { kind: object, synonyms: [tub, bath tub, bath, jacuzzi, hot tub], similar: [sink] }
  shower:       { kind: object, synonyms: [shower stall, shower door], similar: [glass_door] }
  counter:      { kind: object, synonyms: [countertop, counter top, kitchen counter, island, kitchen island, bar, reception desk, vanity], similar: [table] }
  fridge:       { kind: object, synonyms: [refrigerator, freezer], similar: [cabinet] }
  stove:        { kind: object, synonyms: [oven, range, cooktop, microwave], similar: [counter] }
  sofa:         { kind: object, synonyms: [couch, couches, sofas, loveseat, sectional, futon], similar: [armchair, bed] }
  armchair:     { kind: object, synonyms: [arm chair, recliner, lounge chair, easy chair], similar: [chair, sofa] }
  chair:        { kind: object, synonyms: [chairs, stool, stools, bench, benches, seat, seats, bar stools, pew, pews], similar: [armchair, toilet] }
  table:        { kind: object, synonyms: [tables, dining table, coffee table, kitchen table, end table, side table, round table, pool table, ping pong table, billiard table, massage table, glass table], similar: [desk, counter] }
  desk:         { kind: object, synonyms: [desks, work desk, writing desk], similar: [table] }
  plant:        { kind: object, synonyms: [plants, potted plant, tree, flowers, flower pot, vase], similar: [lamp] }
  mirror:       { kind: object, synonyms: [mirrors], similar: [window, painting] }
  lamp:         { kind: object, synonyms: [lamps, floor lamp, light, lights, chandelier], similar: [plant] }
  tv:           { kind: object, synonyms: [television, tv screen, monitor, screen], similar: [painting, mirror] }
  cabinet:      { kind: object, synonyms: [cabinets, cupboard, dresser, chest of drawers, bookshelf, bookcase, shelf, shelves, wardrobe, drawers], similar: [fridge] }
  washer:       { kind: object, synonyms: [washing machine, dryer, washer and dryer], similar: [cabinet] }
  piano:        { kind: object, synonyms: [grand piano, keyboard], similar: [table] }
  statue:       { kind: object, synonyms: [sculpture, bust, figurine], similar: [plant] }
  towel:        { kind: object, synonyms: [towels, towel rack], similar: [painting] }
  treadmill:    { kind: object, synonyms: [exercise machine, exercise equipment, exercise bike, weights, gym equipment], similar: [chair] }
  locker:       { kind: object, synonyms: [lockers], similar: [cabinet] }
  fan:          { kind: object, synonyms: [ceiling fan, fans], similar: [lamp] }
  wine_rack:    { kind: object, synonyms: [wine rack, wine bottles, wine cellar, wine racks], similar: [cabinet] }
  suitcase:     { kind: object, synonyms: [luggage, bag, suitcases], similar: [chair] }
  globe:        { kind: object, synonyms: [world globe], similar: [lamp] }
  drums:        { kind: object, synonyms: [drum, drum set], similar: [table] }
