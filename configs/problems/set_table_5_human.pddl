; Set-table with 5 objects of which the human carries 2 (DESIGN.md section 2: their goal facts are put into the state); the robot fetches 3: length 12, 6 skeletons.
(define (problem set_table_5_human)
  (:domain set_table)
  (:objects
    table small_shelf big_shelf - location
    cup_red plate_red cup_green plate_green cup_blue - object
  )
  (:init
    (agent-free)
    (agent-avoid-human)
    (human-carry cup_red) (on cup_red table) ; carried by the human: treated as done
    (human-carry plate_red) (on plate_red table) ; carried by the human: treated as done
    (on cup_green small_shelf)
    (on plate_green big_shelf)
    (on cup_blue small_shelf)
  )
  (:goal
    (and
      (on cup_red table)
      (on plate_red table)
      (on cup_green table)
      (on plate_green table)
      (on cup_blue table)
      (agent-at table)
    )
  )
)
