<?xml version='1.0' encoding='utf-8'?>
<root BTCPP_format="4" main_tree_to_execute="Informed">
  <!-- The informed reference (formerly "oracle"): the NAMOUnc cost model told the truth, not a lower bound; the NAMOUnc tree with the truth revealed right after the first plan (RevealTruth: every MO's true pose and success rate, the map explored), so each decision is the minimum expected-time one; run as strategy informed (without the blockage terms: nothing is unseen). The TreeNodesModel at the end is generated from the leaves' ports. -->
  <BehaviorTree ID="Informed">
    <Sequence name="mission">
      <PlanPath name="plan_to_goal" path="{path}" static_only="true" />
      <RevealTruth name="reveal_truth" />
      <RetryUntilSuccessful name="until_goal_reached" num_attempts="{max_decisions}">
        <Sequence name="leg">
          <Fallback name="navigate_or_handle_blockage">
            <Parallel name="navigate" success_count="1" failure_count="1">
              <FollowPath name="follow_path" path="{path}" />
              <DetectMOs name="detect_mos" path="{path}" blocking_mo="{blocking_mo}" />
            </Parallel>
            <Sequence name="on_blockage">
              <EstimateOptions name="estimate" blocking_mo="{blocking_mo}" options="{options}" plans="{removal_plans}" />
              <Decide name="decide" options="{options}" blocking_mo="{blocking_mo}" choice="{choice}" forced="{forced_choices}" strategy="laplace" />
              <Fallback name="remove_or_bypass">
                <Sequence name="remove">
                  <IsRemoval name="removal_chosen" choice="{choice}" target="{target_mo}" />
                  <PlanRemoval name="removal_plan" target="{target_mo}" plans="{removal_plans}" plan="{removal_plan}" />
                  <RetryUntilSuccessful name="load_attempts" num_attempts="{max_attempts}">
                    <Sequence name="approach_and_load">
                      <ApproachMO name="approach" plan="{removal_plan}" />
                      <LoadMO name="load" target="{target_mo}" />
                    </Sequence>
                  </RetryUntilSuccessful>
                  <Sequence name="carry">
                    <BackOut name="backout" plan="{removal_plan}" />
                    <TakeStock name="take_stock" plan="{removal_plan}" stock="{stock}" carry_plan="{carry_plan}" leg_started="{carry_started}" replanned="{carry_replanned}" />
                    <NudgeForTurn name="nudge" plan="{carry_plan}" />
                    <CarryToStand name="to_stand" plan="{carry_plan}" leg_started="{carry_started}" replanned="{carry_replanned}" />
                  </Sequence>
                  <RetryUntilSuccessful name="unload_attempts" num_attempts="3">
                    <UnloadMO name="unload" target="{target_mo}" stock="{stock}" />
                  </RetryUntilSuccessful>
                  <PlanPath name="replan" path="{path}" />
                </Sequence>
                <Sequence name="take_bypass">
                  <MarkBypassed name="mark_bypassed" mo="{blocking_mo}" />
                  <PlanPath name="bypass" path="{path}" bypass="{blocking_mo}" />
                </Sequence>
              </Fallback>
            </Sequence>
          </Fallback>
          <AtGoal name="goal_reached" />
        </Sequence>
      </RetryUntilSuccessful>
    </Sequence>
  </BehaviorTree>
  <TreeNodesModel>
    <Action ID="ApproachMO">
      <input_port name="plan" type="RemovalPlan">removal_plan.RemovalPlan to follow</input_port>
    </Action>
    <Condition ID="AtGoal" />
    <Action ID="BackOut">
      <input_port name="plan" type="RemovalPlan">removal_plan.RemovalPlan being carried out</input_port>
    </Action>
    <Action ID="CarryToStand">
      <input_port name="leg_started" type="float">robot time the carry leg started [s]</input_port>
      <input_port name="plan" type="RemovalPlan">removal_plan.RemovalPlan whose carry leg to drive</input_port>
      <input_port name="replanned" type="str" default="">why the carry leg was replanned ('' when it was not)</input_port>
    </Action>
    <Action ID="Decide">
      <input_port name="strategy" type="str" default="laplace">node parameter</input_port>
      <input_port name="blocking_mo" type="int">the blocking MO</input_port>
      <input_port name="forced" type="dict" default="{}">decision number (from 0) -&gt; option to take instead (namo-bench calibration)</input_port>
      <input_port name="options" type="dict" default="{}">option name -&gt; cost Interval [s]</input_port>
      <input_port name="utilities" type="dict" default="{}">option name -&gt; expected time [s] (strategy expected)</input_port>
      <output_port name="choice" type="str">'bypass' or 'remove:&lt;marker id&gt;'</output_port>
    </Action>
    <Action ID="DetectMOs">
      <input_port name="horizon" type="float" default="2.0">node parameter</input_port>
      <input_port name="unknown_horizon" type="float" default="1.0">node parameter</input_port>
      <input_port name="path" type="object">planning.paths.Path being followed</input_port>
      <output_port name="blocking_mo" type="int" default="-1">marker id of the blocking MO</output_port>
    </Action>
    <Action ID="EstimateOptions">
      <input_port name="blocking_mo" type="int">marker id of the blocking MO</input_port>
      <output_port name="options" type="dict">option name -&gt; cost Interval [s]</output_port>
      <output_port name="plans" type="dict">marker id -&gt; removal_plan.RemovalPlan priced</output_port>
      <output_port name="utilities" type="dict">option name -&gt; utility [s]: Laplace midpoint or expected time</output_port>
    </Action>
    <Action ID="FollowLattice">
      <input_port name="lookahead" type="float" default="0.25">node parameter</input_port>
      <input_port name="plan" type="object">lamb_plan.LatticePath to execute</input_port>
    </Action>
    <Action ID="FollowPath">
      <input_port name="path" type="object">planning.paths.Path to follow</input_port>
    </Action>
    <Condition ID="IsRemoval">
      <input_port name="choice" type="str">the decision</input_port>
      <output_port name="target" type="int" default="-1">marker id of the MO to remove</output_port>
    </Condition>
    <Action ID="LambPlan">
      <output_port name="choice" type="str">'goal', 'view' or 'remove:&lt;marker id&gt;'</output_port>
      <output_port name="lattice_path" type="object">lamb_plan.LatticePath to execute</output_port>
      <output_port name="path" type="object">planning.paths.Path of the drive (for DetectMOs)</output_port>
      <output_port name="plans" type="dict" default="{}">marker id -&gt; removal_plan.RemovalPlan of the MO to remove</output_port>
    </Action>
    <Action ID="LoadMO">
      <input_port name="timeout" type="float" default="30.0">node parameter</input_port>
      <input_port name="target" type="int">MO to load</input_port>
    </Action>
    <Action ID="MarkBypassed">
      <input_port name="mo" type="int" default="-1">marker id of the MO being bypassed (-1: none)</input_port>
    </Action>
    <Action ID="NudgeForTurn">
      <input_port name="plan" type="RemovalPlan">removal_plan.RemovalPlan whose carry leg is next</input_port>
    </Action>
    <Action ID="PlanPath">
      <input_port name="bypass" type="int" default="-1">MO being bypassed (-1: none)</input_port>
      <input_port name="static_only" type="bool" default="False">plan on the static map alone (the first plan)</input_port>
      <output_port name="path" type="object">planning.paths.Path in the map frame</output_port>
    </Action>
    <Action ID="PlanRemoval">
      <input_port name="plans" type="dict" default="{}">marker id -&gt; removal_plan.RemovalPlan priced</input_port>
      <input_port name="target" type="int">marker id of the MO to remove</input_port>
      <output_port name="plan" type="RemovalPlan">removal_plan.RemovalPlan to execute</output_port>
    </Action>
    <Action ID="RevealTruth" />
    <Action ID="TakeStock">
      <input_port name="plan" type="RemovalPlan">removal_plan.RemovalPlan being carried out</input_port>
      <output_port name="carry_plan" type="RemovalPlan">removal_plan.RemovalPlan whose carry leg to drive (replanned or not)</output_port>
      <output_port name="leg_started" type="float">robot time the carry leg started [s]</output_port>
      <output_port name="replanned" type="str">why the carry leg was replanned ('' when it was not)</output_port>
      <output_port name="stock" type="StockPose">planning.stock.StockPose where the MO goes</output_port>
    </Action>
    <Action ID="UnloadMO">
      <input_port name="timeout" type="float" default="30.0">node parameter</input_port>
      <input_port name="stock" type="StockPose">planning.stock.StockPose where the MO goes</input_port>
      <input_port name="target" type="int">MO being carried</input_port>
    </Action>
  </TreeNodesModel>
</root>
