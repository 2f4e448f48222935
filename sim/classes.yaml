# Classes the simulator places and perceives. Every name here must be a class
# of the label ontology (contracts/ontology.yaml); a test checks it.
#
# objects: where the generator places each class (room types), how many per
# room (min, max), footprint radius, and which classes the detector may
# report instead (look-alikes).
objects:
  bed:       { rooms: [bedroom], count: [1, 1], radius: 0.9, similar: [sofa] }
  cabinet:   { rooms: [bedroom, office, kitchen, living_room, laundry, closet], count: [0, 1], radius: 0.4, similar: [fridge] }
  mirror:    { rooms: [bathroom, bedroom, foyer], count: [0, 1], radius: 0.2, similar: [window, painting] }
  sink:      { rooms: [bathroom, kitchen, laundry], count: [1, 1], radius: 0.3, similar: [bathtub, counter] }
  toilet:    { rooms: [bathroom], count: [1, 1], radius: 0.3, similar: [chair] }
  bathtub:   { rooms: [bathroom], count: [0, 1], radius: 0.7, similar: [sink] }
  towel:     { rooms: [bathroom], count: [0, 1], radius: 0.15, similar: [painting] }
  counter:   { rooms: [kitchen], count: [1, 1], radius: 0.6, similar: [table] }
  fridge:    { rooms: [kitchen], count: [1, 1], radius: 0.4, similar: [cabinet] }
  stove:     { rooms: [kitchen], count: [0, 1], radius: 0.4, similar: [counter] }
  sofa:      { rooms: [living_room], count: [1, 2], radius: 0.8, similar: [armchair, bed] }
  armchair:  { rooms: [living_room, office, bedroom], count: [0, 1], radius: 0.4, similar: [chair, sofa] }
  tv:        { rooms: [living_room, bedroom], count: [0, 1], radius: 0.3, similar: [painting, mirror] }
  table:     { rooms: [dining_room, kitchen, living_room], count: [1, 1], radius: 0.7, similar: [desk, counter] }
  chair:     { rooms: [dining_room, office, kitchen], count: [1, 3], radius: 0.25, similar: [armchair, toilet] }
  desk:      { rooms: [office], count: [1, 1], radius: 0.6, similar: [table] }
  plant:     { rooms: [living_room, hallway, foyer, office, dining_room], count: [0, 1], radius: 0.25, similar: [lamp] }
  lamp:      { rooms: [living_room, bedroom, office], count: [0, 1], radius: 0.2, similar: [plant] }
  painting:  { rooms: [hallway, living_room, dining_room, bedroom], count: [0, 1], radius: 0.2, similar: [mirror, tv] }
  washer:    { rooms: [laundry], count: [1, 1], radius: 0.4, similar: [cabinet] }
  stairs:    { rooms: [hallway, foyer], count: [0, 1], radius: 0.6, similar: [banister] }
  banister:  { rooms: [hallway, foyer], count: [0, 1], radius: 0.3, similar: [stairs] }
  rug:       { rooms: [living_room, hallway, bedroom], count: [0, 1], radius: 0.5, similar: [] }

# Door kinds, each with its look-alikes and typical widths (min, max metres).
doors:
  door:         { width: [0.8, 1.0], similar: [wooden_door, glass_door, double_doors] }
  double_doors: { width: [1.4, 1.8], similar: [door, glass_door] }
  archway:      { width: [1.0, 1.6], similar: [door] }
  sliding_door: { width: [1.0, 1.4], similar: [glass_door] }
  wooden_door:  { width: [0.8, 1.0], similar: [door] }
  glass_door:   { width: [0.8, 1.2], similar: [sliding_door, door, double_doors] }

rooms: [bedroom, bathroom, closet, hallway, kitchen, living_room, dining_room, office, laundry, foyer]
