# Surface forms of the extended protocol's feedback sentences, for training only
# (`matcha export --reword`, pipeline/export/wording.py; docs/finetune.md, "Wording diversity").
#
# Each entry of `sentences` is one canonical sentence, or a pattern of them whose {field}s stand for
# the words or digits that vary (`It weighs {grams}g.`), and the frames it may be written in. A frame's
# {field} is written as one of the ways `words` or `numbers` list for that field's value; any other
# {name} is one of `fillers`. Every choice is drawn per sentence, seeded per episode; the first
# letter of the result is made upper case. A sentence no entry matches is an error naming it.
#
# None of these forms may come near a sentence of the held-out tables (pipeline/protocols/
# paraphrases.tsv, benchmarks/data/paraphrases_b.tsv): tests/test_export_wording.py enumerates every
# form and checks it. The words below were chosen without the tables' distinctive words (glassy,
# clang, tinkle, thud, chilly, slick, weighty, ...), so that those stay unseen.

fillers:
  hedge: [probably, likely, most probably, apparently, presumably]

numbers:                    # digits, written any of these ways ({kg}: the grams in kilograms)
  grams: ["{value} g", "{value} grams", "{kg} kg"]
  first_percent: ["{value}%", "{value} percent", "{value} per cent"]
  second_percent: first_percent   # the same ways as another field

words:                      # each value the canonical sentence has there, written any of these ways
  material:
    metal: [metal]
    glass: [glass]
    ceramic: [ceramic, porcelain]
    plastic: [plastic]
    fibre: [fibre, fiber]
  first: material
  second: material
  sound:
    resonant and echoing: [resonant and echoing, echoing and resonant, booming and echoing]
    metallic: [metallic, like metal, tinny]
    ringing: [ringing, bell-like]
    tinkling: [tinkling, chiming, jingly]
    tinkling and brittle: [tinkling and brittle, brittle and tinkling, brittle and chiming]
    clinking and rattling: [clinking and rattling, rattling and clinking, clattering]
    rattling: [rattling, rattly, clattery]
    dull: [dull, flat, dead]
    muffled: [muffled, damped, smothered]
    muted: [muted, faint, very quiet]
    silent: [silent, soundless, inaudible]
  touch:
    hard and cold: [hard and cold, cold and hard, hard and cool]
    rigid, cold, and smooth: ["rigid, cold, and smooth", "smooth, cold and rigid", "cold, rigid and smooth"]
    hard: [hard, solid, unyielding]
    hard and smooth: [hard and smooth, smooth and hard, solid and smooth]
    cold and smooth: [cold and smooth, smooth and cold, cool and smooth]
    tough: [tough, robust, durable]
    soft: [soft, squishy, yielding]
    flexible: [flexible, bendy, pliable]
  weight:
    heavy: [heavy, very heavy, hefty]
    a little bit heavy: [a little heavy, slightly heavy, a bit heavy, rather heavy]
    average weight: [of average weight, of medium weight, average in weight]
    not too light nor not too heavy: [not too light and not too heavy, midway between light and heavy, in the middle range of weight]
    light: [light, fairly light, not very heavy]
    lightweight: [very light, extremely light, featherlight]
    underweight: [very light, almost weightless, exceptionally light]

sentences:
  - canonical: "It is probably made of {material}."
    frames:
      - "Sounds like {material}."
      - "The sound suggests {material}."
      - "It is {hedge} {material}, from the sound."
      - "{material}, I think."
      - "My guess from the knock: {material}."
      - "{hedge} made of {material}."
      - "The material is {hedge} {material}."
      - "From the knock, this seems to be {material}."
      - "{material} is the best guess for this one."
  - canonical: "It could be {first} with a {first_percent}% chance, or {second} with a {second_percent}% chance."
    frames:
      - "Either {first} ({first_percent}) or {second} ({second_percent})."
      - "{first_percent} {first}, {second_percent} {second}."
      - "Maybe {first} ({first_percent}), maybe {second} ({second_percent})."
      - "Most likely {first} at {first_percent}, else {second} at {second_percent}."
      - "Chances: {first} {first_percent}, {second} {second_percent}."
      - "{first} with {first_percent} odds, {second} with {second_percent}."
  - canonical: "There is no obvious impact sound."
    frames:
      - "Nothing audible on impact."
      - "The knock made no obvious sound."
      - "There was no noticeable sound from the impact."
      - "Hardly any impact sound."
      - "No distinct impact noise."
  - canonical: "It sounds {sound}."
    frames:
      - "A {sound} sound."
      - "{sound}, when knocked."
      - "Knocking on it: {sound}."
      - "{sound}."
      - "Knock: {sound}."
      - "The impact is {sound}."
      - "When struck it sounds {sound}."
      - "Knocked, it is {sound}."
  - canonical: "It feels {touch}."
    frames:
      - "To the touch it is {touch}."
      - "The surface feels {touch}."
      - "Touching it: {touch}."
      - "{touch}."
      - "Touch: {touch}."
      - "{touch} to the touch."
      - "Pressed, it feels {touch}."
  - canonical: "It weighs {weight}."
    frames:
      - "It is {weight}."
      - "The weighing says {weight}."
      - "Weighing it: {weight}."
      - "{weight}."
      - "{weight}, once weighed."
      - "Lifted, it feels {weight}."
  - canonical: "It weighs {grams}g."
    frames:
      - "It weighs {grams}."
      - "Weight: {grams}."
      - "{grams}."
      - "Its mass is {grams}."
      - "{grams}, once weighed."
      - "It comes to {grams}."
      - "Weighed at {grams}."
  - canonical: "The robot cannot reach it."
    frames: ["It is out of reach.", "The arm can't get to it.", "Too far away for the robot to reach.", "Unreachable for the robot."]
  - canonical: "The grasp failed."
    frames: ["The pick did not work.", "Grasping it failed.", "The robot could not grasp it.", "The grip failed."]
  - canonical: "It slipped out of the grasp."
    frames: ["It fell out of the robot's hand.", "The object slipped away.", "It was dropped during the grasp."]
  - canonical: "The robot failed to knock on it."
    frames: ["Knocking on it did not work.", "The knock failed.", "The robot could not knock on it."]
  - canonical: "The robot failed to touch it."
    frames: ["Touching it did not work.", "The touch failed.", "The robot could not touch it."]
  - canonical: "The robot failed to weigh it."
    frames: ["Weighing it did not work.", "The weigh attempt failed.", "The robot could not weigh it."]
  - canonical: "It is in the container."
    frames: ["It landed in the container.", "The container holds it now.", "Placed in the container."]
  - canonical: "It is not in the container."
    frames: ["The container is still empty.", "It missed the container.", "Not in the container."]
