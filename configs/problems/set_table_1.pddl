; Set-table: 1 object(s) on the two shelves, all to the table; the robot starts at no location. Tie-shortest: length 4, 1 skeletons.
(define (problem set_table_1)
  (:domain set_table)
  (:objects
    table small_shelf big_shelf - location
    cup_red - object
  )
  (:init
    (agent-free)
    (agent-avoid-human)
    (on cup_red small_shelf)
  )
  (:goal
    (and
      (on cup_red table)
      (agent-at table)
    )
  )
)
