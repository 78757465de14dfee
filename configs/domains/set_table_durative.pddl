; Durative variant of the set-table domain with the paper's phase durations in
; 10 Hz steps: move 30, pick 5, place 5. Conditions and effects are flattened
; for the search; Dijkstra uses the durations as costs.
(define (domain set_table)
  (:requirements :strips :typing :negative-preconditions :durative-actions)
  (:types location object)
  (:constants
    table small_shelf big_shelf - location
    cup_red cup_green cup_blue cup_pink plate_pink plate_red plate_green plate_blue jug bowl - object
  )
  (:predicates
    (agent-at ?l - location)
    (on ?x - object ?l - location)
    (agent-free)
    (agent-avoid-human)
    (agent-carry ?x - object)
    (human-carry ?x - object)
  )
  (:durative-action move
    :parameters (?l - location)
    :duration (= ?duration 30)
    :condition ()
    :effect (and (at end (not (agent-at ?*))) (at end (agent-at ?l)))
  )
  (:durative-action pick
    :parameters (?x - object ?l - location)
    :duration (= ?duration 5)
    :condition (and (at start (agent-at ?l)) (at start (on ?x ?l))
                    (over all (not (human-carry ?x))) (at start (agent-free)))
    :effect (and (at end (not (on ?x ?l))) (at start (not (agent-free))) (at end (agent-carry ?x)))
  )
  (:durative-action place
    :parameters (?x - object ?l - location)
    :duration (= ?duration 5)
    :condition (and (at start (agent-at ?l)) (at start (agent-carry ?x)))
    :effect (and (at end (not (agent-carry ?x))) (at end (on ?x ?l)) (at end (agent-free)))
  )
)
