; Set-table: 2 object(s) on the two shelves, all to the table; the robot starts at no location. Tie-shortest: length 8, 2 skeletons.
(define (problem set_table_2)
  (:domain set_table)
  (:objects
    table small_shelf big_shelf - location
    cup_red plate_red - object
  )
  (:init
    (agent-free)
    (agent-avoid-human)
    (on cup_red small_shelf)
    (on plate_red big_shelf)
  )
  (:goal
    (and
      (on cup_red table)
      (on plate_red table)
      (agent-at table)
    )
  )
)
