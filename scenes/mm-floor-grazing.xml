<!-- A room-sized floor, tilted panels, a mirror and a mesh in millimetres (coordinates in the thousands), seen at grazing angles under near and far point lights: self-hits of spawned rays. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world">
            <lookat origin="300, 200, 3000" target="700, -2600, -20000" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
            <string name="component_format" value="float32"/>
        </film>
    </sensor>
    <shape type="rectangle" id="floor">   <!-- a 40 m square floor sloping 8 degrees away, 1.3 m below the camera -->
        <transform name="to_world">
            <scale value="20000"/>
            <rotate x="1" angle="-98"/>
            <rotate y="1" angle="24"/>
            <translate x="300" y="-1500" z="0"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.65, 0.55"/></bsdf>
    </shape>
    <shape type="rectangle" id="tilted_panel">   <!-- a 3 m panel leaning back -->
        <transform name="to_world">
            <scale value="1500"/>
            <rotate x="1" angle="-63.5"/>
            <rotate y="1" angle="-21.7"/>
            <translate x="4500" y="-1400" z="-9000"/>
        </transform>
        <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.55, 0.75"/></bsdf></bsdf>
    </shape>
    <shape type="rectangle" id="mirror_wall">   <!-- a mirror almost along the view direction -->
        <transform name="to_world">
            <scale x="3000" y="1200"/>
            <rotate y="1" angle="71.3"/>
            <translate x="-1500.7" y="-1145.3" z="-5000"/>
        </transform>
        <bsdf type="conductor">
            <string name="material" value="none"/>
        </bsdf>
    </shape>
    <shape type="obj" id="tetrahedron">   <!-- the seed room's tetrahedron, 150 times larger, 10 m away -->
        <string name="filename" value="meshes/tetrahedron.obj"/>
        <transform name="to_world">
            <scale value="150"/>
            <translate x="2317" y="-720" z="-3000"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.3, 0.25"/></bsdf>
    </shape>
    <emitter type="point">   <!-- near: 250 mm above the floor -->
        <point name="position" x="1200" y="-1776" z="-4500"/>
        <rgb name="intensity" value="3e6, 2.6e6, 2e6"/>
    </emitter>
    <emitter type="point">   <!-- far and high -->
        <point name="position" x="9000" y="14000" z="-30000"/>
        <rgb name="intensity" value="4e8, 4e8, 4.4e8"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.04, 0.05, 0.07"/>
    </emitter>
</scene>
