# Surface forms of the extended protocol's feedback sentences, for training only
# (`matcha export --reword`, pipeline/export/wording.py; docs/finetune.md, "It reads many wordings
# of one sentence").
#
# Each entry of `sentences` is one canonical sentence, or a pattern of them whose {field}s stand for
# the words or digits that vary (`It weighs {grams}g.`), and the frames it may be written in. A frame's
# {field} is written as one of the ways `words` or `numbers` list for that field's value; any other
# {name} is one of `fillers`. Every choice is drawn per sentence, seeded per episode; the first
# letter of the result is made upper case. An entry's `value_frames` add whole sentences for one
# value of a field (`It is leaden.` for heavy alone), drawn like its other frames: they carry the
# value without its canonical word, so that reading cannot be copying that word. A sentence no
# entry matches is an error naming it. The 61 canonical sentences (numbers as fields) get 6 to 432
# forms each, median 105; the checks enumerate 7,796 (the grams at six sizes).
#
# Held out: tests/test_export_wording.py enumerates every form and checks that none comes near a
# sentence of the held-out tables (pipeline/protocols/paraphrases.tsv, benchmarks/data/
# paraphrases_b.tsv), and that none has a word of theirs that no canonical sentence has (glassy,
# clang, thud, chilly, slick, weighty, tap, scale, lift, somewhat, moderate, likely, surface, ...;
# function words and the unit "grams" aside): write a synonym that is in neither table. The weight
# words keep the ordinal bands (metal > glass > ceramic > plastic > fibre): no form of one band is
# another's, and the comparative ones say which side of average and how far ("slightly above
# average weight" is glass, "well above" metal; "below average weight" plastic, "far below" fibre).

fillers:
  hedge: [probably, apparently, presumably, seemingly, very probably, quite probably, plausibly]

numbers:                    # digits, written any of these ways ({kg}: the grams in kilograms), all exact
  grams: ["{value} g", "{value} grams", "{value} grammes", "{kg} kg", "{kg} kilograms"]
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
    resonant and echoing: [resonant and echoing, echoing and resonant, booming and echoing, resonant, deep and echoing, resounding, sonorous and echoing]
    metallic: [metallic, distinctly metallic, clearly metallic, tinny, brassy, metallic and hard-edged]
    ringing: [ringing, pealing, sustained and ringing, ringing and sustained, long and ringing, resonant and ringing]
    tinkling: [tinkling, jingling, jingly, pinging, high and jingling, bright and tinkling]
    tinkling and brittle: [tinkling and brittle, brittle and tinkling, brittle and jingling, jingling and brittle, brittle and pinging, "tinkling, brittle"]
    clinking and rattling: [clinking and rattling, rattling and clinking, "clinking, rattling", clinky and rattly, rattly and clinky, clinking and jangling]
    rattling: [rattling, rattly, jangly, jangling, loose and rattling, rattling loosely]
    dull: [dull, dead, toneless, deadened, dull and dead, thick and dull]
    muffled: [muffled, damped, smothered, stifled, dampened, thick and muffled]
    muted: [muted, faint, very quiet, quiet, very faint, subdued, hushed]
    silent: [silent, soundless, inaudible, noiseless, totally silent, completely silent]
  touch:
    hard and cold: [hard and cold, cold and hard, solid and cold, cold and solid, rigid and cold, unyielding and cold]
    rigid, cold, and smooth: ["rigid, cold, and smooth", "smooth, cold and rigid", "cold, rigid and smooth", "rigid, cold and sleek", "solid, cold and smooth", "cold, smooth and rigid"]
    hard: [hard, solid, unyielding, rigid, inflexible, rock-hard]
    hard and smooth: [hard and smooth, smooth and hard, solid and smooth, smooth and solid, sleek and hard, hard and sleek]
    cold and smooth: [cold and smooth, smooth and cold, sleek and cold, cold and sleek, "smooth, cold", "cold, smooth"]
    tough: [tough, robust, durable, resilient, rugged, stout]
    soft: [soft, squishy, yielding, spongy, cushiony, plush, soft and yielding]
    flexible: [flexible, bendy, pliable, supple, bendable, pliant]
  weight:                   # each band's forms name that band alone: never a neighbour's
    heavy: [heavy, very heavy, hefty, really heavy, decidedly heavy, well above average weight, much heavier than average, among the heaviest]
    a little bit heavy: [a little heavy, slightly heavy, a bit heavy, mildly heavy, heavyish, slightly above average weight, a little heavier than average, "heavier than average, but not very heavy"]
    average weight: [of average weight, of medium weight, average in weight, medium-weight, of ordinary weight, of typical weight, of normal weight, squarely average in weight, of intermediate weight, of regular weight, of everyday weight]
    not too light nor not too heavy: [not too light and not too heavy, midway between light and heavy, in the middle range of weight, halfway between light and heavy, "not heavy, not light", of a weight between light and heavy, not light and not heavy either]
    light: [light, fairly light, a little light, slightly light, light in weight, below average weight, "light, though not very light", lightish]
    lightweight: [very light, extremely light, featherlight, light as a feather, practically weightless, far below average weight, very light indeed, of very little weight]
    underweight: [very light, exceptionally light, nearly weightless, practically weightless, featherlight, far below average weight, remarkably light, of very little weight]

sentences:
  - canonical: "It is probably made of {material}."
    frames:
      - "The sound suggests {material}."
      - "It is {hedge} {material}, going by the sound."
      - "{material}, I think."
      - "My guess, going by the knock: {material}."
      - "{hedge} made of {material}."
      - "The material is {hedge} {material}."
      - "Knocked, this seems to be {material}."
      - "{material} is the best guess for it."
      - "The knock says it is {hedge} {material}."
      - "I would guess {material}, going by the knock."
      - "Going by its sound, the material is {hedge} {material}."
      - "The impact sound suggests {material}."
      - "{material}, {hedge}."
      - "Knocked, it is {hedge} {material}."
      - "Its material is {hedge} {material}."
      - "{hedge}, it is made of {material}."
      - "A {material} item, {hedge}, by its sound."
      - "You knocked on {material}, {hedge}."
  - canonical: "It could be {first} with a {first_percent}% chance, or {second} with a {second_percent}% chance."
    frames:
      - "Either {first} ({first_percent}) or {second} ({second_percent})."
      - "{first_percent} {first}, {second_percent} {second}."
      - "Maybe {first} ({first_percent}), maybe {second} ({second_percent})."
      - "Probably {first} at {first_percent}, else {second} at {second_percent}."
      - "Chances: {first} {first_percent}, {second} {second_percent}."
      - "{first} with {first_percent} odds, {second} with {second_percent}."
      - "The knock is unsure: {first} at {first_percent}, {second} at {second_percent}."
      - "Two candidates: {first} ({first_percent}) and {second} ({second_percent})."
      - "There is a {first_percent} chance of {first} and a {second_percent} chance of {second}."
      - "It might be {second} ({second_percent}), though {first} is more probable ({first_percent})."
      - "{first}: {first_percent}; {second}: {second_percent}."
      - "I would say {first} ({first_percent}), or else {second} ({second_percent})."
  - canonical: "There is no obvious impact sound."
    frames:
      - "The knock made no obvious sound."
      - "There was no noticeable sound on impact."
      - "No distinct impact noise."
      - "The impact made no sound worth noting."
      - "Knocking on it made no obvious sound."
      - "No impact sound to speak of."
      - "Impact sound: none to speak of."
      - "I could not make out any impact sound."
      - "No noticeable noise on impact."
      - "The impact was without any obvious sound."
  - canonical: "It sounds {sound}."
    frames:
      - "{sound}, when knocked."
      - "Knocking on it: {sound}."
      - "{sound}."
      - "Knock: {sound}."
      - "The impact is {sound}."
      - "Knocked, it sounds {sound}."
      - "Knocked, it is {sound}."
      - "Its sound is {sound}."
      - "When knocked, it is {sound}."
      - "The sound of the knock was {sound}."
      - "You would call the knock {sound}."
      - "On impact the sound is {sound}."
      - "I knocked on it and it was {sound}."
      - "Sound on impact: {sound}."
      - "{sound}, going by the knock."
  - canonical: "It feels {touch}."
    frames:
      - "To the touch it is {touch}."
      - "Touching it: {touch}."
      - "{touch}."
      - "Touch: {touch}."
      - "{touch} to the touch."
      - "Touch it and it is {touch}."
      - "Touched, it feels {touch}."
      - "When touched, it is {touch}."
      - "By touch: {touch}."
      - "You would say it feels {touch}."
      - "I touched it: {touch}."
      - "The touch reveals it is {touch}."
      - "{touch}, going by touch."
      - "The touch says it is {touch}."
    value_frames:           # whole sentences that carry one value, mostly without its canonical word
      touch:
        hard and cold: ["It is rock-solid and has a chill to it.", "Unyielding, with a chill.", "A chilled, solid thing."]
        rigid, cold, and smooth: ["It is sleek, chilled and unyielding.", "Unyielding, chilled and sleek to the touch."]
        hard: ["It does not yield in the least.", "Solid as stone to the touch.", "It is rock-solid."]
        hard and smooth: ["Solid and sleek to the touch.", "It is unyielding and sleek."]
        cold and smooth: ["It is chilled and sleek.", "Sleek, with a chill to it."]
        tough: ["Rugged to the touch.", "It withstands a squeeze.", "It seems robust and durable."]
        soft: ["It yields to a squeeze.", "It dents when squeezed.", "Squishy to the touch."]
        flexible: ["It bows when squeezed.", "It warps when squeezed.", "Pliable to the touch."]
  - canonical: "It weighs {weight}."
    frames:
      - "It is {weight}."
      - "{weight}."
      - "{weight}, once weighed."
      - "Picked up, it feels {weight}."
      - "Weighed, it is {weight}."
      - "The weigh-in says it is {weight}."
      - "When weighed, it is {weight}."
      - "It turns out {weight} when weighed."
      - "I weighed it: {weight}."
      - "You will find it {weight}."
      - "It seems {weight}."
      - "The weight check: {weight}."
      - "It proves {weight} once weighed."
    value_frames:           # whole sentences that carry one band, mostly without its canonical word
      weight:
        heavy: ["It is a burden to carry.", "It is massive for its size.", "The robot hauls it up with great strain.", "A dense, ponderous block.", "Its heft is enormous.", "The load is tremendous for the robot.", "It is a brick of a load.", "Carrying it is a strain for the robot.", "A dense and massive load.", "It is leaden.", "It has plenty of heft.", "It drags the robot's wrist down.", "Raising it strains the motors.", "Quite a load: it is ponderous.", "It is as dense as lead.", "A big load for the robot to raise.", "Its mass is large."]
        a little bit heavy: ["It has some heft to it.", "A shade heftier than the usual load.", "Just over the typical heft.", "A little more heft than the typical load.", "It is a trace heavier than the norm.", "Above the centre of the range, though not by much.", "Slightly hefty.", "A load a shade above the norm.", "Carrying it is a mild strain.", "Its mass is a touch above the usual.", "It pulls down a bit more than usual.", "A load a little over the usual.", "Its heft is a notch over the norm.", "Raising it asks a bit more of the motors than usual.", "Mildly hefty, no more.", "Its mass is slightly above the typical."]
        average weight: ["Its heft is ordinary.", "Its heft is middle-of-the-road.", "A run-of-the-mill load.", "Its mass is unexceptional.", "The usual amount of heft.", "A standard-issue load.", "An intermediate load.", "Its heft is par for a block.", "A so-so load.", "Its mass is regular.", "An unremarkable load.", "Its mass is in the usual range.", "A typical load, no more and no less.", "Its heft is standard.", "An everyday load for the robot.", "Its mass is unremarkable.", "No surprise in its heft.", "A medium load.", "Its mass is in the normal range."]
        not too light nor not too heavy: ["Its heft sits between the extremes.", "Not a feather, not a brick.", "Its heft is in between.", "Between featherweight and leaden.", "Not light, and not heavy either.", "Its mass sits in the centre, far from either extreme.", "An in-between load.", "Its heft is intermediate.", "A load in the centre of the range.", "Not a burden, not a featherweight.", "Halfway along the range of loads.", "Its mass is in the centre of the range.", "No extreme: a medium load.", "Its heft is in the middle of the range."]
        light: ["Carrying it is no strain.", "A smallish load.", "Its mass is below the norm, though not far below.", "It has low heft, but more than a feather.", "Raising it is a small job for the motors.", "Its mass is a bit below the typical.", "It puts a small strain on the motors.", "A small load for the robot.", "It has little heft.", "It goes up without strain.", "Not much of a load.", "Its mass is low.", "The robot raises it with ease.", "A slight load, below the usual.", "Its heft is a notch below the norm.", "It puts little strain on the motors."]
        lightweight: &fibre_weight ["It is weightless, or near enough.", "Practically massless.", "Scarcely heavier than a feather.", "A wisp of a load.", "Its mass is tiny.", "Its heft is trifling.", "Its mass is minuscule.", "For its size, it has scarcely any mass.", "Scarcely any mass.", "It is as airy as a feather.", "The robot scarcely notices the load.", "A featherweight.", "Its mass is negligible.", "There is scarcely any heft to it.", "It puts no strain on the motors whatever.", "The load is a mere wisp.", "Its heft is close to zero."]
        underweight: *fibre_weight
  - canonical: "It weighs {grams}g."
    frames:
      - "It weighs {grams}."
      - "Weight: {grams}."
      - "{grams}."
      - "Its mass is {grams}."
      - "{grams}, once weighed."
      - "It amounts to {grams}."
      - "Weighed at {grams}."
      - "The weigh-in shows {grams}."
      - "Weighed, it is {grams}."
      - "I weighed it: {grams}."
      - "It has a mass of {grams}."
      - "The weight measured {grams}."
      - "You will find it weighs {grams}."
      - "{grams} when weighed."
      - "Mass: {grams}."
  - canonical: "The robot cannot reach it."
    frames: ["It is out of reach.", "Too far for the robot to reach.", "Unreachable for the robot.", "The robot can't get to it.", "It lies beyond the robot's reach.", "Reaching it is not possible for the robot.", "It is too far to reach."]
  - canonical: "The grasp failed."
    frames: ["The pick did not work.", "Grasping it failed.", "The robot could not grasp it.", "The grasp was unsuccessful.", "No grasp: the attempt failed.", "Failed to grasp it.", "The attempt to grasp it failed."]
  - canonical: "It slipped out of the grasp."
    frames: ["It fell out of the robot's grasp.", "The grasp lost it: it slipped.", "It slipped and fell from the grasp.", "It slipped loose during the grasp.", "The robot's grasp let it slip.", "It slipped free of the grasp."]
  - canonical: "The robot failed to knock on it."
    frames: ["Knocking on it did not work.", "The knock failed.", "The robot could not knock on it.", "The attempt to knock on it failed.", "The knock was unsuccessful.", "Knocking failed."]
  - canonical: "The robot failed to touch it."
    frames: ["Touching it did not work.", "The touch failed.", "The robot could not touch it.", "The attempt to touch it failed.", "The touch was unsuccessful.", "Touching failed."]
  - canonical: "The robot failed to weigh it."
    frames: ["It could not be weighed.", "The weigh attempt failed.", "The robot could not weigh it.", "The attempt to weigh it failed.", "The weigh-in was unsuccessful.", "It was not weighed: the attempt failed."]
  - canonical: "It is in the container."
    frames: ["Success: it went in the container.", "The container has it.", "Placed in the container.", "There it is, in the container.", "The robot put it in the container.", "The pick worked: it is in the container."]
  - canonical: "It is not in the container."
    frames: ["The container is still empty.", "It missed the container.", "Not in the container.", "It stayed out of the container.", "The container does not have it.", "It failed to go in the container."]
