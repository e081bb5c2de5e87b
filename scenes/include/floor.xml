<!-- The floor of instances.xml, included (from include/instance-materials.xml, so relative to it) as a scene. -->
<scene version="3.0.0">
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="8"/>
            <translate y="-1"/>
        </transform>
        <ref id="floor_grey"/>
    </shape>
</scene>
