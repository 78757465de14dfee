; Set-table: 6 object(s) on the two shelves, all to the table; the robot starts at no location. Tie-shortest: length 24, 720 skeletons.
(define (problem set_table_6)
  (:domain set_table)
  (:objects
    table small_shelf big_shelf - location
    cup_red plate_red cup_green plate_green cup_blue plate_blue - object
  )
  (:init
    (agent-free)
    (agent-avoid-human)
    (on cup_red small_shelf)
    (on plate_red big_shelf)
    (on cup_green small_shelf)
    (on plate_green big_shelf)
    (on cup_blue small_shelf)
    (on plate_blue big_shelf)
  )
  (:goal
    (and
      (on cup_red table)
      (on plate_red table)
      (on cup_green table)
      (on plate_green table)
      (on cup_blue table)
      (on plate_blue table)
      (agent-at table)
    )
  )
)
