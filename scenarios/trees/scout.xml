<?xml version="1.0" encoding="UTF-8"?>
<!-- A scout's prior knowledge, as Groot2 saves it (BehaviorTree.CPP v4).
     Two items, each Sequence(conditions, what to do): red targets go to the
     red zone; a yellow target is taken only when nothing is in the way.
     Groot2 takes the palette of leaves from `ikt bt export` with palette. -->
<root BTCPP_format="4" main_tree_to_execute="scout">
  <BehaviorTree ID="scout">
    <Fallback>
      <Sequence>
        <target_seen/>
        <target_is_red/>
        <pick/>
        <dest_red/>
      </Sequence>
      <Sequence>
        <target_seen/>
        <target_is_yellow/>
        <Inverter>
          <obstacle_near/>
        </Inverter>
        <pick/>
        <dest_yellow/>
      </Sequence>
    </Fallback>
  </BehaviorTree>
</root>
