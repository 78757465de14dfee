; The paper's set-table domain (DESIGN.md section 1): one robot fetches objects
; between the table and two shelves, one object at a time.
(define (domain set_table)
  (:requirements :strips :typing :negative-preconditions)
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
  ; ?* is a wildcard: the robot leaves wherever it was.
  (:action move
    :parameters (?l - location)
    :precondition ()
    :effect (and (not (agent-at ?*)) (agent-at ?l))
  )
  (:action pick
    :parameters (?x - object ?l - location)
    :precondition (and (agent-at ?l) (on ?x ?l) (not (human-carry ?x)) (agent-free))
    :effect (and (not (on ?x ?l)) (not (agent-free)) (agent-carry ?x))
  )
  (:action place
    :parameters (?x - object ?l - location)
    :precondition (and (agent-at ?l) (agent-carry ?x))
    :effect (and (not (agent-carry ?x)) (on ?x ?l) (agent-free))
  )
)
