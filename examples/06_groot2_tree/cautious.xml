<?xml version="1.0" encoding="UTF-8"?>
<!-- A cautious scout, as Groot2 saves a tree (BehaviorTree.CPP v4). Each
     child of the Fallback is one knowledge item, Sequence(conditions, what to
     do): a yellow or blue target is picked up only when nothing is in the
     way. Other robots can learn these items by asking or by eavesdropping. -->
<root BTCPP_format="4" main_tree_to_execute="cautious">
  <BehaviorTree ID="cautious">
    <Fallback>
      <Sequence>
        <target_seen/>
        <target_is_yellow/>
        <Inverter>
          <obstacle_near/>
        </Inverter>
        <pick/>
        <dest_yellow/>
      </Sequence>
      <Sequence>
        <target_seen/>
        <target_is_blue/>
        <Inverter>
          <obstacle_near/>
        </Inverter>
        <pick/>
        <dest_blue/>
      </Sequence>
    </Fallback>
  </BehaviorTree>
</root>
