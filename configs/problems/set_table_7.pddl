; Set-table: 7 object(s) on the two shelves, all to the table; the robot starts at no location. Tie-shortest: length 28, 5040 skeletons.
(define (problem set_table_7)
  (:domain set_table)
  (:objects
    table small_shelf big_shelf - location
    cup_red plate_red cup_green plate_green cup_blue plate_blue bowl - object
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
    (on bowl small_shelf)
  )
  (:goal
    (and
      (on cup_red table)
      (on plate_red table)
      (on cup_green table)
      (on plate_green table)
      (on cup_blue table)
      (on plate_blue table)
      (on bowl table)
      (agent-at table)
    )
  )
)
