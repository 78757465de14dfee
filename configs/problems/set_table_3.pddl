; Set-table: 3 object(s) on the two shelves, all to the table; the robot starts at no location. Tie-shortest: length 12, 6 skeletons.
(define (problem set_table_3)
  (:domain set_table)
  (:objects
    table small_shelf big_shelf - location
    cup_red plate_red cup_green - object
  )
  (:init
    (agent-free)
    (agent-avoid-human)
    (on cup_red small_shelf)
    (on plate_red big_shelf)
    (on cup_green small_shelf)
  )
  (:goal
    (and
      (on cup_red table)
      (on plate_red table)
      (on cup_green table)
      (agent-at table)
    )
  )
)
