<!-- The course-report room: coloured walls, glass, gold and diffuse spheres, a tetrahedron, two point lights. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="960"/>
    <default name="height" value="640"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <string name="fov_axis" value="y"/>
        <float name="fov" value="75"/>
        <transform name="to_world">
            <lookat origin="0, 0, 0" target="0, 0, -1" up="0, 1, 0"/>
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

    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.75, 0.15, 0.15"/></bsdf>
    <bsdf type="diffuse" id="blue"><rgb name="reflectance" value="0.15, 0.2, 0.75"/></bsdf>
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.8, 0.8, 0.8"/></bsdf>
    <bsdf type="diffuse" id="floor_grey"><rgb name="reflectance" value="0.75, 0.75, 0.75"/></bsdf>
    <bsdf type="diffuse" id="back"><rgb name="reflectance" value="0.7, 0.7, 0.7"/></bsdf>

    <!-- Walls are rectangles ([-1,1]^2 at z = 0, normal +z) mapped by exact matrices
         (no rotations, so no cos(90 deg) rounding); every normal faces into the room. -->
    <shape type="rectangle" id="left_wall">   <!-- x = -15, normal +x -->
        <transform name="to_world">
            <matrix value="0 0 1 -15   0 10 0 0   -30 0 0 0   0 0 0 1"/>
        </transform>
        <ref id="red"/>
    </shape>
    <shape type="rectangle" id="right_wall">  <!-- x = +15, normal -x -->
        <transform name="to_world">
            <matrix value="0 0 -1 15   0 10 0 0   30 0 0 0   0 0 0 1"/>
        </transform>
        <ref id="blue"/>
    </shape>
    <shape type="rectangle" id="floor">       <!-- y = -10, normal +y -->
        <transform name="to_world">
            <matrix value="15 0 0 0   0 0 1 -10   0 -30 0 0   0 0 0 1"/>
        </transform>
        <ref id="floor_grey"/>
    </shape>
    <shape type="rectangle" id="ceiling">     <!-- y = +10, normal -y -->
        <transform name="to_world">
            <matrix value="15 0 0 0   0 0 -1 10   0 30 0 0   0 0 0 1"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="back_wall">   <!-- z = -30, normal +z -->
        <transform name="to_world">
            <matrix value="15 0 0 0   0 10 0 0   0 0 1 -30   0 0 0 1"/>
        </transform>
        <ref id="back"/>
    </shape>

    <shape type="sphere" id="glass_sphere">
        <point name="center" x="0" y="-8" z="-15"/>
        <float name="radius" value="2"/>
        <bsdf type="dielectric">
            <float name="int_ior" value="1.5"/>
            <float name="ext_ior" value="1.0"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="gold_sphere">
        <point name="center" x="-8" y="-8" z="-20"/>
        <float name="radius" value="2"/>
        <!-- Gold as RGB eta/k (used verbatim by Mitsuba's rgb variants). -->
        <bsdf type="conductor">
            <rgb name="eta" value="0.143119, 0.374957, 1.44248"/>
            <rgb name="k" value="3.98316, 2.38572, 1.60322"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="diffuse_sphere">
        <point name="center" x="8" y="-8" z="-20"/>
        <float name="radius" value="2"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.2, 0.8"/></bsdf>
    </shape>

    <shape type="obj" id="tetrahedron">
        <string name="filename" value="meshes/tetrahedron.obj"/>
        <boolean name="face_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.94, 0.75, 0.31"/></bsdf>
    </shape>

    <emitter type="point">
        <point name="position" x="0" y="9" z="-25"/>
        <rgb name="intensity" value="250, 250, 250"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="0" y="9" z="-15"/>
        <rgb name="intensity" value="250, 250, 250"/>
    </emitter>
</scene>
