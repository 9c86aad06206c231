<library path="lib/libhsbc_rviz">
  <class name="hsbc_alignment/AnswerPanel" type="hsbc_rviz::AnswerPanel" base_class_type="rviz::Panel">
    <description>Answer preference queries: First better / Second better / Equal / Can't tell (keys 1, 2, E, S),
      with the pending and answered counts; shows the preference server's message when an answer is refused.</description>
  </class>
</library>
